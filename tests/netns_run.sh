#!/usr/bin/env bash
# Run a command with its DDS traffic confined to loopback.
#
#   tests/netns_run.sh CMD [ARGS...]
#
# Preferred: a private network namespace (unshare -n, or unshare -rn for a
# non-root user where user namespaces are allowed) in which only `lo` exists,
# with multicast on and 224.0.0.0/4 routed to lo, so RustDDS and Fast DDS
# discover each other by multicast and nothing can reach any other interface or
# any other process's DDS domain.
#
# Fallback when no namespace can be made: Fast DDS restricted to 127.0.0.1
# (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and tests/fastdds_localhost.xml) and
# our RustDDS nodes restricted by FTS_DDS_LOCALHOST_ONLY=1 (honoured by fts_node).
#
# Exports FTS_NET_ISOLATION=netns|localhost for the harness (conftest.py refuses
# to open DDS without it). Nested calls run the command directly.
set -euo pipefail

if [ "$#" -eq 0 ]; then
    echo "netns_run: error: no command given (usage: tests/netns_run.sh CMD [ARGS...])" >&2
    exit 2
fi

TESTS_DIR=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)

if [ -n "${FTS_NET_ISOLATION:-}" ]; then
    exec "$@"
fi

# Second stage, inside the new namespace: bring up loopback with multicast.
if [ "$1" = --fts-netns-inner ]; then
    shift
    ip link set lo up
    ip link set lo multicast on
    ip route add 224.0.0.0/4 dev lo
    others=$(ip -o link show | awk -F': ' '$2 != "lo" {print $2}')
    if [ -n "$others" ]; then
        echo "netns_run: error: unexpected interfaces in the namespace: $others" >&2
        exit 1
    fi
    export FTS_NET_ISOLATION=netns
    exec "$@"
fi

if command -v unshare >/dev/null 2>&1 && command -v ip >/dev/null 2>&1; then
    if unshare -n true 2>/dev/null; then
        exec unshare -n -- bash "$TESTS_DIR/netns_run.sh" --fts-netns-inner "$@"
    fi
    if unshare -rn true 2>/dev/null; then
        exec unshare -rn -- bash "$TESTS_DIR/netns_run.sh" --fts-netns-inner "$@"
    fi
    why="unshare -n and unshare -rn both failed (no privilege for network namespaces)"
else
    why="'unshare' or 'ip' is not installed (util-linux, iproute2)"
fi

echo "netns_run: warning: no private network namespace: $why; restricting Fast DDS and RustDDS to 127.0.0.1 instead" >&2
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export FTS_DDS_LOCALHOST_ONLY=1
export FASTDDS_DEFAULT_PROFILES_FILE="$TESTS_DIR/fastdds_localhost.xml"
case "${ROS_DISTRO:-}" in humble|iron|jazzy) export FASTRTPS_DEFAULT_PROFILES_FILE="$TESTS_DIR/fastdds_localhost.xml" ;; esac
export FTS_NET_ISOLATION=localhost
exec "$@"
