# One human skeleton: the 13 joints of the study, or another layout.
#
# header.stamp: stamp of the sensor data it was estimated from.
# header.frame_id: frame of the joint positions, radar_link by default
#   (REP 103: x along boresight, y left, z up).

# Joint layouts.
uint8 LAYOUT_STUDY13 = 0      # the 13 joints below, in this order

# Joint indices of LAYOUT_STUDY13.
uint8 HEAD = 0
uint8 RIGHT_SHOULDER = 1
uint8 LEFT_SHOULDER = 2
uint8 RIGHT_ELBOW = 3
uint8 LEFT_ELBOW = 4
uint8 RIGHT_WRIST = 5
uint8 LEFT_WRIST = 6
uint8 RIGHT_HIP = 7
uint8 LEFT_HIP = 8
uint8 RIGHT_KNEE = 9
uint8 LEFT_KNEE = 10
uint8 RIGHT_ANKLE = 11
uint8 LEFT_ANKLE = 12
uint8 NUM_JOINTS_STUDY13 = 13

int32 NO_TRACK = -1

std_msgs/Header header
uint8 layout                      # one of LAYOUT_*
geometry_msgs/Point[] joints      # joint positions in header.frame_id, m; length = joints of the layout
float32[] confidence              # per joint, 0..1; 0 means missing (its position is meaningless)
float32 score                     # overall confidence of the skeleton, 0..1
int32 track_id                    # NO_TRACK when not tracked
string pose_label                 # e.g. "star", "arms_raised"; empty when unknown
