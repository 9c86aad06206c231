<?xml version="1.0"?>
<!-- A session with people, the paper's protocol: the synthetic teacher gives the first `simulated_labels` labels,
     then people answer (every answer in the dataset is marked with who gave it; several people may answer at once).
     Every query is rendered as a clip (both segments side by side) before a person is shown it, and the oldest
     pending one is replayed as markers for rviz's 3D view (query_markers):
       roslaunch hsbc_alignment learn_human.launch session_dir:=/tmp/h1
       rosrun hsbc_alignment label_queries.py, in another terminal, with the option "name" (who answers) and
       "open" (show the clips; see the README for the exact command line)
     or the rviz panel. Defaults: cartpole, HSBC with gamma 0.3, 50 simulated (oracle) labels, then people, 10 rounds
     (the paper's "50 simulated + 50 human labels"). -->
<launch>
  <arg name="task" default="cartpole" doc="a task name under config/tasks (cartpole, walker, humanoid, reacher) or a task YAML (a relative path: from where roslaunch runs)"/>
  <arg name="method" default="hsbc" doc="the learner: hsbc, bt or any registered one (rosrun hsbc_alignment hsbc_session --learners lists them with their settings)"/>
  <arg name="gamma" default="0.3" doc="HSBC's cut: a member may disagree with N - floor((1 - gamma) N) labels of a batch; auto: estimated from the labels"/>
  <arg name="seed" default="1" doc="one seed fixes the whole session, whatever the thread count"/>
  <arg name="rounds" default="10" doc="rounds of N labels (10: the paper's 50 simulated + 50 human labels)"/>
  <arg name="simulated_labels" default="50" doc="labels the synthetic teacher gives before people answer; 0: people from the first query"/>
  <arg name="teacher" default="oracle" doc="the simulated labels' teacher"/>
  <arg name="teacher_delay" default="0" doc="seconds the synthetic teacher waits per group of queries"/>
  <arg name="planners" default="1" doc="planner nodes (0: plan inside the learner)"/>
  <arg name="threads" default="2" doc="threads of the learner and of each planner"/>
  <arg name="session_dir" default="$(optenv HSBC_SESSION_DIR /tmp/hsbc_human)" doc="the session's directory (a relative path: from where roslaunch runs)"/>
  <arg name="config" default="$(find hsbc_alignment)/config/session.yaml" doc="the session file (config/session.yaml)"/>
  <arg name="args" default="" doc="(optional, empty by default) more session overrides, &quot;key=value key=value&quot; (hsbc_session's syntax)"/>
  <arg name="ttl" default="0" doc="seconds a query stays asked before it is asked again; 0: never"/>
  <arg name="resume" default="false" doc="continue the session in session_dir (after a crash or a kill), with the arguments it was started with"/>
  <arg name="resume_rounds" default="0" doc="with resume: the session's rounds set anew (as many as done: end it there); 0: its own"/>
  <arg name="respawn" default="true" doc="a node that is killed or crashes is started again and the session goes on; false: it stays dead"/>
  <arg name="node_prefix" value="$(eval find('hsbc_alignment') + '/scripts/respawn_node.py' if respawn else '')"/>
  <arg name="clip_dir" default="$(arg session_dir)/clips" doc="where the query clips are written"/>
  <arg name="clip_format" default="gif" doc="gif or mp4 (Debian's ffmpeg)"/>
  <arg name="clip_width" default="320" doc="pixels of one segment's view"/>
  <arg name="clip_height" default="240" doc="pixels of one segment's view"/>
  <arg name="clip_fps" default="20" doc="frames per second of the clips"/>

  <include file="$(find hsbc_alignment)/launch/learn.launch">
    <arg name="task" value="$(arg task)"/>
    <arg name="method" value="$(arg method)"/>
    <arg name="gamma" value="$(arg gamma)"/>
    <arg name="seed" value="$(arg seed)"/>
    <arg name="rounds" value="$(arg rounds)"/>
    <arg name="teacher" value="$(eval 'none' if int(simulated_labels) == 0 else teacher)"/>
    <arg name="teacher_limit" value="$(arg simulated_labels)"/>
    <arg name="teacher_delay" value="$(arg teacher_delay)"/>
    <arg name="planners" value="$(arg planners)"/>
    <arg name="threads" value="$(arg threads)"/>
    <arg name="session_dir" value="$(arg session_dir)"/>
    <arg name="config" value="$(arg config)"/>
    <arg name="args" value="$(arg args)"/>
    <arg name="ttl" value="$(arg ttl)"/>
    <arg name="resume" value="$(arg resume)"/>
    <arg name="resume_rounds" value="$(arg resume_rounds)"/>
    <arg name="respawn" value="$(arg respawn)"/>
  </include>

  <node pkg="hsbc_alignment" type="clip_renderer" name="clip_renderer" output="screen" launch-prefix="$(arg node_prefix)">
    <param name="config" value="$(arg config)" type="str"/>
    <param name="args" value="task=$(arg task) $(arg args)" type="str"/>
    <param name="clip_dir" value="$(arg clip_dir)" type="str"/>
    <param name="format" value="$(arg clip_format)" type="str"/>
    <param name="width" value="$(arg clip_width)"/>
    <param name="height" value="$(arg clip_height)"/>
    <param name="fps" value="$(arg clip_fps)"/>
    <param name="session_status" value="/learner/status" type="str"/>
  </node>
  <!-- the oldest pending query replayed in rviz's 3D view (rviz/human.rviz): both segments as markers, side by side -->
  <node pkg="hsbc_alignment" type="query_markers" name="query_markers" output="screen" launch-prefix="$(arg node_prefix)">
    <param name="config" value="$(arg config)" type="str"/>
    <param name="args" value="task=$(arg task) $(arg args)" type="str"/>
    <param name="fps" value="$(arg clip_fps)"/>
    <param name="session_status" value="/learner/status" type="str"/>
  </node>
</launch>
