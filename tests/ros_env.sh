# Source this (bash) after tests/setup_ros_venv.sh:   . tests/ros_env.sh
#
# Sets up the ROS 2 environment of the fts_sensing test harness:
#   FTS_PYTHON        the python that has rclpy (tests/.venv/bin/python or the system's python3)
#   ROS_DISTRO        kilted in venv mode (keeps yours in system mode)
#   RMW_IMPLEMENTATION=rmw_fastrtps_cpp
#   AMENT_PREFIX_PATH, LD_LIBRARY_PATH, PYTHONPATH, CMAKE_PREFIX_PATH
#                     the venv's ROS 2 and the colcon install of fts_msgs (tests/install)
#   FASTDDS_DEFAULT_PROFILES_FILE / FASTRTPS_DEFAULT_PROFILES_FILE
#                     tests/fastdds_large_images.xml (4 MiB socket buffers for large images),
#                     unless already set.
# Safe to source more than once.

if [ -n "${BASH_SOURCE:-}" ]; then
    FTS_TESTS_DIR=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
elif [ -z "${FTS_TESTS_DIR:-}" ]; then
    FTS_TESTS_DIR=$(pwd)/tests
fi
export FTS_TESTS_DIR

_fts_prepend() { # _fts_prepend VAR DIR: put DIR first in the path list VAR, once
    eval "_fts_cur=\${$1:-}"
    case ":$_fts_cur:" in
        *":$2:"*) ;;
        *) if [ -n "$_fts_cur" ]; then eval "export $1=\"\$2:\$_fts_cur\""; else eval "export $1=\"\$2\""; fi ;;
    esac
    unset _fts_cur
}

_fts_mode=venv
if [ -f "$FTS_TESTS_DIR/install/fts_env_mode" ]; then
    _fts_mode=$(cat "$FTS_TESTS_DIR/install/fts_env_mode")
fi

if [ "$_fts_mode" = venv ]; then
    if [ ! -x "$FTS_TESTS_DIR/.venv/bin/python" ]; then
        echo "ros_env.sh: error: $FTS_TESTS_DIR/.venv is missing; run tests/setup_ros_venv.sh first" >&2
        unset _fts_mode
        return 1 2>/dev/null || exit 1
    fi
    export FTS_PYTHON="$FTS_TESTS_DIR/.venv/bin/python"
    export ROS_DISTRO=kilted
    export ROS_VERSION=2
    export ROS_PYTHON_VERSION=3
    _fts_prepend PATH "$FTS_TESTS_DIR/.venv/bin"
    _fts_prepend AMENT_PREFIX_PATH "$FTS_TESTS_DIR/.venv"
    _fts_prepend CMAKE_PREFIX_PATH "$FTS_TESTS_DIR/.venv"
    _fts_prepend LD_LIBRARY_PATH "$FTS_TESTS_DIR/.venv/lib"
else
    export FTS_PYTHON
    FTS_PYTHON=$(command -v python3)
fi

if [ -f "$FTS_TESTS_DIR/install/setup.sh" ]; then
    # colcon's setup.sh trips `set -u`
    case $- in *u*) _fts_had_u=1; set +u ;; *) _fts_had_u=0 ;; esac
    COLCON_CURRENT_PREFIX="$FTS_TESTS_DIR/install" . "$FTS_TESTS_DIR/install/local_setup.sh"
    [ "$_fts_had_u" = 1 ] && set -u
    unset _fts_had_u
    # The fastrtps typesupport needs the package libs on LD_LIBRARY_PATH before
    # Python starts (an RPATH is not enough).
    for _fts_lib in "$FTS_TESTS_DIR"/install/*/lib; do
        [ -d "$_fts_lib" ] && _fts_prepend LD_LIBRARY_PATH "$_fts_lib"
    done
    unset _fts_lib
else
    echo "ros_env.sh: warning: $FTS_TESTS_DIR/install/setup.sh is missing (fts_msgs not built); run tests/setup_ros_venv.sh" >&2
fi

export RMW_IMPLEMENTATION=rmw_fastrtps_cpp
: "${FASTDDS_DEFAULT_PROFILES_FILE:=$FTS_TESTS_DIR/fastdds_large_images.xml}"
case "${ROS_DISTRO:-}" in humble|iron|jazzy) : "${FASTRTPS_DEFAULT_PROFILES_FILE:=$FASTDDS_DEFAULT_PROFILES_FILE}"; export FASTRTPS_DEFAULT_PROFILES_FILE ;; esac
export FASTDDS_DEFAULT_PROFILES_FILE
unset _fts_mode
unset -f _fts_prepend
