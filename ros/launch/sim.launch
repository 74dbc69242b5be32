<!-- The simulated machine, the navigator and a bag of the run:
     `roslaunch forestnav sim.launch scenario:=$PWD/scenarios/square.yaml bag:=/tmp/square.bag`.
     The run ends when ros-sim does (the mission over); the bag replays with `forestnav replay`. -->
<launch>
  <arg name="scenario"/>
  <arg name="seed" default="1"/>
  <arg name="speed" default="1"/>
  <arg name="bag" default="forestnav_run.bag"/>
  <param name="/use_sim_time" value="true"/>
  <node name="forestnav_sim" pkg="forestnav" type="forestnav_ros_sim" output="screen" required="true"
        args="$(arg scenario) --seed $(arg seed) --speed $(arg speed)"/>
  <node name="forestnav" pkg="forestnav" type="forestnav_ros" output="screen"
        args="--scenario $(arg scenario) --seed $(arg seed) --autostart --wait-for-recorder 20"/>
  <node name="record" pkg="rosbag" type="record" output="screen"
        args="-O $(arg bag) /gps/fix /imu/data /imu/mag /obstacles /people /cmd_vel /odom /forestnav/levels
              /forestnav/setup /forestnav/inputs /forestnav/decision /diagnostics"/>
</launch>
