<launch>
  <!-- The lab's demo.launch as the API nodes run it: the same args, node name and private
       parameters, plus a remap of the private topic ~in and a global parameter. -->
  <arg name="x_num" default="25" />
  <arg name="x_min" default="-10.0" />
  <arg name="random_downsample" default="0.1" />
  <param name="conformance_global" value="3" />
  <node name="mapper" pkg="mapping" type="mapping_node.py" output="screen">
    <remap from="~in" to="/scan" />
    <param name="frames/sensor" value="base_link" />
    <param name="frames/fixed" value="odom" />
    <param name="update/occupied" value="0.7" />
    <param name="update/free" value="0.3" />
    <param name="x/num" value="$(arg x_num)" />
    <param name="x/min" value="$(arg x_min)" />
    <param name="random_downsample" value="$(arg random_downsample)" />
    <param name="label" value="lab 6" />
    <param name="flag" value="true" />
  </node>
</launch>
