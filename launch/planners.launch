<?xml version="1.0"?>
<!-- `count` planner nodes, planner_1 .. planner_<count> (this file includes itself once per node). Each owns the task
     given by `config` and `args` (the learner's session settings) and serves ~plan (hsbc_alignment/PlanTrajectory).
     On several machines: start planner nodes there under these names (or give the learner ~planner_names). -->
<launch>
  <arg name="count" default="1"/>
  <arg name="config" default="$(find hsbc_alignment)/config/session.yaml"/>
  <arg name="args" default=""/>
  <arg name="threads" default="2"/>
  <arg name="publish_rate" default="30"/>
  <arg name="session_status" default=""/>  <!-- e.g. /learner/status: the planners end when it says done -->
  <arg name="node_prefix" default=""/>  <!-- e.g. .../scripts/respawn_node.py: a killed planner is started again -->
  <node if="$(eval int(count) > 0)" pkg="hsbc_alignment" type="planner" name="planner_$(arg count)" output="screen" launch-prefix="$(arg node_prefix)">
    <param name="config" value="$(arg config)" type="str"/>
    <param name="args" value="$(arg args)" type="str"/>
    <param name="threads" value="$(arg threads)"/>
    <param name="publish_rate" value="$(arg publish_rate)"/>
    <param name="session_status" value="$(arg session_status)" type="str"/>
  </node>
  <include if="$(eval int(count) > 1)" file="$(find hsbc_alignment)/launch/planners.launch">
    <arg name="count" value="$(eval int(count) - 1)"/>
    <arg name="config" value="$(arg config)"/>
    <arg name="args" value="$(arg args)"/>
    <arg name="threads" value="$(arg threads)"/>
    <arg name="publish_rate" value="$(arg publish_rate)"/>
    <arg name="session_status" value="$(arg session_status)"/>
    <arg name="node_prefix" value="$(arg node_prefix)"/>
  </include>
</launch>
