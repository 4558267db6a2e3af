# Metadata of one frame of the AMCW laser range scanner (scanner_driver).
#
# Angular model: pixel (row i, column j) looks along the unit vector, in the
# scanner optical frame (REP-103 optical: z forward, x right, y down),
#   d = [cos(el_i) * sin(az_j), -sin(el_i), cos(el_i) * cos(az_j)]
# with az_j = column_azimuth_rad[j] (positive to the right) and
# el_i = row_elevation_rad[i] (positive up). Row 0 is the top row.
#
# Timing: pixel (i, j) was measured at header.stamp + row_time_offset_s[i]
# + column_time_offset_s[j]. header.stamp is the mid time of the scan and
# is shared by every image of the frame.
#
# Egocentric to common frame: row_reference_from_scanner[i] rotates a vector
# measured in the optical frame at row i's time into the reference frame: the
# optical frame's orientation at header.stamp. Correcting every row with it
# undoes the platform's roll, pitch and yaw during the scan.

std_msgs/Header header

uint32 width
uint32 height
float64[] column_azimuth_rad
float64[] row_elevation_rad
float64[] row_time_offset_s
float64[] column_time_offset_s
geometry_msgs/Quaternion[] row_reference_from_scanner

# Scan and frame timing [s].
float64 scan_duration_s
float64 frame_period_s
uint64 frame_index

# Modulation in use for this frame.
string modulation_mode
float64[] modulation_frequencies_hz
# Ambiguity interval of each modulation frequency, c / 2f [m].
float64[] ambiguity_intervals_m
# Unambiguous interval after two-frequency unwrapping (the beat interval
# Ra(1) Ra(2) / (Ra(1) - Ra(2)), or Ra for a single frequency) [m].
float64 unambiguous_interval_m
float64 min_range_m
float64 max_range_m

# Signal-to-noise summary over the pixels with a return [dB].
float32 snr_min_db
float32 snr_median_db
float32 snr_max_db
float64 snr_threshold_db
uint32 valid_pixels
# Pixels with a return whose S/N was below threshold (reflectance gating).
uint32 gated_pixels
