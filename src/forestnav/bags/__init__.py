"""ROS 1 and ROS 2 bags in and out, with rosbags (pure Python: no ROS install needed).

`contract` names the topics a ROS node publishes so that its bag replays exactly; `export` writes a
forestnav MCAP record as a bag of standard messages plus those topics; `replay` replays a bag, exactly
when it has the contract topics, otherwise by binning its NavSatFix, Imu and MagneticField into ticks.
"""
