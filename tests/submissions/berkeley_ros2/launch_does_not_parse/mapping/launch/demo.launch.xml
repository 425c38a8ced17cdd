<launch>
  <!-- Topics. -->
  <arg name="sensor_topic" default="/scan" />
  <arg name="vis_topic" default="/vis/map" />

  <!-- Frames. -->
  <arg name="sensor_frame" default="base_link" />
  <arg name="fixed_frame" default="odom" />

  <!-- Update parameters. -->
  <arg name="occupied_update" default="0.7" />
  <arg name="occupied_threshold" default="0.97" />
  <arg name="free_update" default="0.3" />
  <arg name="free_threshold" default="0.03" />

  <!-- Dimensions and bounds. -->
  <arg name="x_num" default="25">
  <arg name="x_min" default="-10.0" />
  <arg name="x_max" default="10.0" />
  <arg name="y_num" default="25" />
  <arg name="y_min" default="-10.0" />
  <arg name="y_max" default="10.0" />

  <!-- Random downsampling fraction. -->
  <arg name="random_downsample" default="0.1" />

  <!-- Mapping node. -->
  <node pkg="mapping" exec="mapping_node" name="mapper" output="screen">
    <param name="frames/sensor" value="$(var sensor_frame)" />
    <param name="frames/fixed" value="$(var fixed_frame)" />

    <param name="topics/sensor" value="$(var sensor_topic)" />
    <param name="topics/vis" value="$(var vis_topic)" />

    <param name="update/occupied" value="$(var occupied_update)" />
    <param name="update/occupied_threshold" value="$(var occupied_threshold)" />
    <param name="update/free" value="$(var free_update)" />
    <param name="update/free_threshold" value="$(var free_threshold)" />

    <param name="x/num" value="$(var x_num)" />
    <param name="x/min" value="$(var x_min)" />
    <param name="x/max" value="$(var x_max)" />
    <param name="y/num" value="$(var y_num)" />
    <param name="y/min" value="$(var y_min)" />
    <param name="y/max" value="$(var y_max)" />

    <param name="random_downsample" value="$(var random_downsample)" />
  </node>
</launch>
<!-- Known submission: the x_num arg lost its "/" (line 17), so the XML does not parse. -->
