# All skeletons seen at one instant (several people).
# header.stamp: stamp of the sensor data; header.frame_id: frame of every skeleton's joints.
std_msgs/Header header
Skeleton[] skeletons
