"""The DCA1000 capture card: its UDP protocol, command client, frame assembly, receiver and a fake card. No ROS import."""
