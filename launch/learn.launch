<?xml version="1.0"?>
<!-- A learning session: the learner (HSBC or the BT baseline), `planners` planner nodes (MuJoCo + MPPI; 0: the
     learner plans in its own process), the preference server (the session's preference dataset) and, unless teacher
     is "none", the synthetic teacher.
     Defaults: cartpole, HSBC with gamma 0.3 (one vote of slack for 20 % false labels), a teacher flipping exactly 2 of every 10 labels (20 % false), headless.
     With teacher:=none the queries wait for a person: see scripts/ and `rosservice call /preference_server/answer`.
     The launch ends by itself, exit status 0, when the session is done: every other node ends once the learner's
     status says done (or failed), then the learner ends. A node killed on the way is started again (respawn). -->
<launch>
  <!-- the nodes' log lines reach a pipe line by line (roslaunch ... | tee log), not when a buffer fills -->
  <env name="ROSCONSOLE_STDOUT_LINE_BUFFERED" value="1"/>
  <arg name="task" default="cartpole" doc="a task name under config/tasks (cartpole, walker, humanoid, reacher) or a task YAML (a relative path: from where roslaunch runs)"/>
  <arg name="method" default="hsbc" doc="the learner: hsbc, bt or any registered one (rosrun hsbc_alignment hsbc_session --learners lists them with their settings)"/>
  <arg name="teacher" default="flips:2" doc="the synthetic teacher (flips:E, mistake:EPS, stoc:BETA, ..., chained with +); none: people or a program answer"/>
  <arg name="teacher_delay" default="0" doc="seconds the synthetic teacher waits per group of queries"/>
  <arg name="teacher_limit" default="0" doc="the synthetic teacher answers only the first this many queries (0: all)"/>
  <arg name="gamma" default="0.3" doc="HSBC's cut: a member may disagree with N - floor((1 - gamma) N) labels of a batch; auto: estimated from the labels"/>
  <arg name="seed" default="1" doc="one seed fixes the whole session, whatever the thread count"/>
  <arg name="rounds" default="51" doc="rounds of N labels"/>
  <arg name="threads" default="2" doc="threads of the learner (training; planning with planners:=0) and, unless planner_threads says otherwise, of each planner"/>
  <arg name="planners" default="1" doc="planner nodes (0: plan inside the learner)"/>
  <arg name="planner_threads" default="$(arg threads)" doc="MPPI threads of each planner node"/>
  <arg name="parallel_rollouts" default="$(eval max(1, int(planners)))" doc="rollouts requested at once, one per planner; the session depends on it (not on the planner count): set it to compare sessions run with different numbers of planners"/>
  <arg name="planner_rate" default="30" doc="Hz of the planners' JointState / tf while they execute; 0: off"/>
  <arg name="session_dir" default="$(optenv HSBC_SESSION_DIR /tmp/hsbc_session)" doc="the session's directory (a relative path: from where roslaunch runs)"/>
  <arg name="config" default="$(find hsbc_alignment)/config/session.yaml" doc="the session file (config/session.yaml)"/>
  <arg name="args" default="" doc="(optional, empty by default) more session overrides, &quot;key=value key=value&quot; (hsbc_session's syntax)"/>
  <arg name="ttl" default="0" doc="seconds a query stays asked before it is asked again; 0: never"/>
  <arg name="sync" default="false" doc="fdatasync every dataset record"/>
  <arg name="resume" default="false" doc="continue the session in session_dir (after a crash or a kill), with the arguments it was started with"/>
  <arg name="resume_rounds" default="0" doc="with resume: the session's rounds set anew (as many as done: end it there); 0: its own"/>
  <arg name="bag" default="" doc="(optional, empty by default) also write the preference dataset (queries and answers) to this bag file"/>
  <!-- a node that is killed or crashes is started again (scripts/respawn_node.py): the learner resumes from its
       checkpoint, the server reopens its dataset, the teacher takes its answer stream back; false: it stays dead -->
  <arg name="respawn" default="true" doc="a node that is killed or crashes is started again and the session goes on; false: it stays dead"/>
  <arg name="node_prefix" value="$(eval find('hsbc_alignment') + '/scripts/respawn_node.py' if respawn else '')"/>
  <!-- the learner's: also ends the launch when the session has ended (a launch that started its own master would
       otherwise stay up with it) -->
  <arg name="learner_prefix" value="$(eval find('hsbc_alignment') + '/scripts/respawn_node.py --end-launch' + ('' if respawn else ' --max-restarts 0'))"/>
  <arg name="session_status" default="/learner/status" doc="the topic whose done ends the other nodes (empty: they run until stopped)"/>
  <!-- the session's teacher setting: "none" when people answer (the task then needs no ground-truth reward) -->
  <arg name="session_teacher" value="$(arg teacher)"/>
  <arg name="session_args" value="task=$(arg task) method=$(arg method) teacher=$(arg session_teacher) gamma=$(arg gamma) seed=$(arg seed) rounds=$(arg rounds) threads=$(arg threads) parallel_rollouts=$(arg parallel_rollouts) $(arg args)"/>

  <node pkg="hsbc_alignment" type="preference_server" name="preference_server" output="screen" launch-prefix="$(arg node_prefix)">
    <param name="dataset" value="$(arg session_dir)/preferences.log" type="str"/>
    <param name="sync" value="$(arg sync)"/>
    <param name="bag" value="$(arg bag)" type="str"/>
    <param name="session_status" value="$(arg session_status)" type="str"/>
  </node>

  <node if="$(eval teacher != 'none')" pkg="hsbc_alignment" type="synthetic_teacher" name="synthetic_teacher" output="screen" launch-prefix="$(arg node_prefix)">
    <param name="teacher" value="$(arg teacher)" type="str"/>
    <param name="seed" value="$(arg seed)"/>
    <param name="delay" value="$(arg teacher_delay)"/>
    <param name="limit" value="$(arg teacher_limit)"/>
    <param name="session_status" value="$(arg session_status)" type="str"/>
    <!-- its answer stream, so that a session resumed after the whole launch stopped gets the answers it would have -->
    <param name="state_file" value="$(arg session_dir)/teacher.state" type="str"/>
    <param name="resume" value="$(arg resume)"/>
  </node>

  <include if="$(eval int(planners) > 0)" file="$(find hsbc_alignment)/launch/planners.launch">
    <arg name="count" value="$(arg planners)"/>
    <arg name="config" value="$(arg config)"/>
    <arg name="args" value="$(arg session_args)"/>
    <arg name="threads" value="$(arg planner_threads)"/>
    <arg name="publish_rate" value="$(arg planner_rate)"/>
    <arg name="session_status" value="$(arg session_status)"/>
    <arg name="node_prefix" value="$(arg node_prefix)"/>
  </include>

  <node pkg="hsbc_alignment" type="learner" name="learner" output="screen" launch-prefix="$(arg learner_prefix)">
    <param name="config" value="$(arg config)" type="str"/>
    <param name="session_dir" value="$(arg session_dir)" type="str"/>
    <param name="ttl" value="$(arg ttl)"/>
    <param name="resume" value="$(arg resume)"/>
    <param name="resume_rounds" value="$(arg resume_rounds)"/>
    <param name="planners" value="$(arg planners)"/>
    <param name="args" value="$(arg session_args)" type="str"/>
  </node>
</launch>
