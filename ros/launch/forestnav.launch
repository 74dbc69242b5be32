<!-- The navigator on the machine: `roslaunch forestnav forestnav.launch machine:=M.yaml mission:=MI.yaml`.
     Remap the inputs to your drivers' topics here (duro_ros, velodyne + adaptive_clustering, a people
     detector), and bridge ~levels to the microcontroller (rosserial) as the thesis's box did. -->
<launch>
  <arg name="machine"/>
  <arg name="mission"/>
  <arg name="autostart" default="false"/>
  <arg name="gnss_topic" default="gps/fix"/>
  <arg name="imu_topic" default="imu/data"/>
  <arg name="mag_topic" default="imu/mag"/>
  <arg name="obstacles_topic" default="obstacles"/>
  <arg name="people_topic" default="people"/>
  <node name="forestnav" pkg="forestnav" type="forestnav_ros" output="screen" required="true"
        args="--machine $(arg machine) --mission $(arg mission) $(eval '--autostart' if autostart else '')">
    <remap from="gps/fix" to="$(arg gnss_topic)"/>
    <remap from="imu/data" to="$(arg imu_topic)"/>
    <remap from="imu/mag" to="$(arg mag_topic)"/>
    <remap from="obstacles" to="$(arg obstacles_topic)"/>
    <remap from="people" to="$(arg people_topic)"/>
  </node>
</launch>
