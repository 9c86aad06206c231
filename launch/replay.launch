<?xml version="1.0"?>
<!-- Learns again from a recorded preference dataset (preferences.log of an earlier session, e.g. of human labels, or
     a bag recorded with learn.launch bag:=FILE.bag / converted with hsbc_dataset to-bag), round by round as the
     queries were asked: no teacher, no preference server. Any method and gamma, e.g.
       roslaunch hsbc_alignment replay.launch dataset:=sessions/X/preferences.log method:=bt session_dir:=/tmp/r
       roslaunch hsbc_alignment replay.launch dataset:=/tmp/labels.bag -->
<launch>
  <!-- the nodes' log lines reach a pipe line by line (roslaunch ... | tee log), not when a buffer fills -->
  <env name="ROSCONSOLE_STDOUT_LINE_BUFFERED" value="1"/>
  <arg name="dataset" doc="the recorded dataset: a session's preferences.log or a bag (a relative path: from where roslaunch runs)"/>
  <arg name="task" default="cartpole" doc="the dataset's task: a name under config/tasks or a task YAML"/>
  <arg name="method" default="hsbc" doc="the learner: hsbc, bt or any registered one (rosrun hsbc_alignment hsbc_session --learners lists them with their settings)"/>
  <arg name="gamma" default="0.3" doc="HSBC's cut: a member may disagree with N - floor((1 - gamma) N) labels of a batch; auto: estimated from the labels"/>
  <arg name="seed" default="1" doc="one seed fixes the whole session, whatever the thread count"/>
  <arg name="threads" default="2" doc="threads of the learner"/>
  <!-- not $HSBC_SESSION_DIR, which names a session of learn.launch: a replay needs a directory of its own -->
  <arg name="session_dir" default="/tmp/hsbc_replay" doc="the replay's own directory (a relative path: from where roslaunch runs)"/>
  <arg name="config" default="$(find hsbc_alignment)/config/session.yaml" doc="the session file (config/session.yaml)"/>
  <arg name="args" default="" doc="(optional, empty by default) more session overrides, &quot;key=value key=value&quot; (hsbc_session's syntax)"/>
  <!-- the launch ends with the replay, also when roslaunch started its own master (a replay is not restarted: it
       would start over on its own files) -->
  <node pkg="hsbc_alignment" type="learner" name="learner" output="screen"
        launch-prefix="$(find hsbc_alignment)/scripts/respawn_node.py --end-launch --max-restarts 0">
    <param name="config" value="$(arg config)" type="str"/>
    <param name="session_dir" value="$(arg session_dir)" type="str"/>
    <param name="replay" value="$(arg dataset)" type="str"/>
    <param name="args" value="task=$(arg task) method=$(arg method) gamma=$(arg gamma) seed=$(arg seed) threads=$(arg threads) $(arg args)" type="str"/>
  </node>
</launch>
