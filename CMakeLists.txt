cmake_minimum_required(VERSION 3.16)
project(hsbc_alignment LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()
option(HSBC_NATIVE "Generate code for this machine's CPU (-march=native); turn off for portable binaries" ON)
if(HSBC_NATIVE)
  add_compile_options(-march=native)
endif()
add_compile_options(-Wall -Wextra -Wno-unused-parameter)
# AddressSanitizer + UndefinedBehaviorSanitizer for every target (scripts/sanitize_tests.sh builds the core tests with
# it in a workspace of its own): any report aborts the program, so a test that triggers one fails.
option(HSBC_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer (tests: scripts/sanitize_tests.sh)" OFF)
if(HSBC_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()

find_package(catkin REQUIRED COMPONENTS roscpp std_msgs std_srvs sensor_msgs geometry_msgs visualization_msgs
  actionlib_msgs actionlib tf2_ros rosbag_storage rviz pluginlib message_generation)
find_package(Eigen3 REQUIRED NO_MODULE)
find_package(mujoco REQUIRED)
find_package(yaml-cpp REQUIRED)
find_package(muparser REQUIRED)   # declared ground-truth rewards (Debian's libmuparser-dev)
find_package(Threads REQUIRED)

add_message_files(FILES Trajectory.msg Clip.msg ClipList.msg Segment.msg Query.msg QueryHeader.msg Answer.msg PendingQueries.msg RewardEnsemble.msg LearningStatus.msg)
add_service_files(FILES SubmitQueries.srv ListPending.srv AnswerQuery.srv GetAnswers.srv GetStatus.srv)
add_action_files(FILES PlanTrajectory.action)
generate_messages(DEPENDENCIES std_msgs actionlib_msgs)

catkin_package(
  INCLUDE_DIRS include
  LIBRARIES hsbc_core hsbc_config hsbc_render hsbc_ros hsbc_rviz
  CATKIN_DEPENDS message_runtime roscpp std_msgs std_srvs sensor_msgs geometry_msgs visualization_msgs actionlib_msgs
    actionlib tf2_ros rosbag_storage
)

# ---- ROS-free core: Eigen, MuJoCo, muParser and the standard library only (checked by scripts/check_core_deps.sh)
add_library(hsbc_core
  src/core/thread_pool.cpp
  src/core/reward_ensemble.cpp
  src/core/dense_kernels.cpp
  src/core/task.cpp
  src/core/true_rewards.cpp
  src/core/reward_expression.cpp
  src/core/trajectory.cpp
  src/core/mppi.cpp
  src/core/learner.cpp
  src/core/learners/hsbc.cpp
  src/core/learners/hsbc_reference_trainer.cpp
  src/core/learners/hsbc_active_set_trainer.cpp
  src/core/learners/bt.cpp
  src/core/learners/rime.cpp
  src/core/teacher.cpp
  src/core/query.cpp
  src/core/rollout_provider.cpp
  src/core/evaluation.cpp
  src/core/session.cpp
  src/core/checkpoint.cpp
  src/core/preference_store.cpp
)
target_include_directories(hsbc_core PUBLIC include)
target_link_libraries(hsbc_core PUBLIC Eigen3::Eigen mujoco::mujoco Threads::Threads PRIVATE muparser::muparser)

# ---- YAML config loaders (yaml-cpp), outside the core
add_library(hsbc_config src/config/config_loader.cpp)
target_include_directories(hsbc_config PUBLIC include)
target_compile_definitions(hsbc_config PRIVATE HSBC_SOURCE_CONFIG_DIR="${CMAKE_CURRENT_SOURCE_DIR}/config")
target_link_libraries(hsbc_config PUBLIC hsbc_core yaml-cpp)

# ---- offscreen rendering (MuJoCo + OSMesa, no ROS, no X server) and clips through Debian's ffmpeg
find_package(PkgConfig REQUIRED)
pkg_check_modules(OSMESA REQUIRED IMPORTED_TARGET osmesa)
add_library(hsbc_render src/render/offscreen_renderer.cpp)
target_include_directories(hsbc_render PUBLIC include)
target_link_libraries(hsbc_render PUBLIC hsbc_core PkgConfig::OSMESA)
target_compile_definitions(hsbc_render PRIVATE HSBC_SOURCE_SCRIPTS_DIR="${CMAKE_CURRENT_SOURCE_DIR}/scripts")

add_executable(hsbc_session src/tools/hsbc_session.cpp)
target_link_libraries(hsbc_session hsbc_config hsbc_render)
add_executable(hsbc_task src/tools/hsbc_task.cpp)
target_link_libraries(hsbc_task hsbc_config hsbc_render)

# ---- ROS layer: message converters and the node classes; each node's main() only wires them
add_library(hsbc_ros
  src/ros/conversions.cpp
  src/ros/preference_server.cpp
  src/ros/synthetic_teacher.cpp
  src/ros/learner_node.cpp
  src/ros/launch_directory.cpp
  src/ros/planner_node.cpp
  src/ros/action_rollout_provider.cpp
  src/ros/dataset_bag.cpp
  src/ros/query_markers.cpp
)
target_include_directories(hsbc_ros PUBLIC include ${catkin_INCLUDE_DIRS})
target_link_libraries(hsbc_ros PUBLIC hsbc_config hsbc_render ${catkin_LIBRARIES})
add_dependencies(hsbc_ros ${PROJECT_NAME}_generate_messages_cpp)
foreach(node preference_server synthetic_teacher learner planner query_markers)
  add_executable(${node} src/nodes/${node}_node.cpp)
  target_link_libraries(${node} hsbc_ros)
endforeach()

add_executable(clip_renderer src/nodes/clip_renderer_node.cpp src/ros/clip_renderer.cpp)
target_link_libraries(clip_renderer hsbc_ros hsbc_render)

# ---- rviz panel plugin (Qt, the version rviz was built with)
find_package(Qt5 ${rviz_QT_VERSION} EXACT REQUIRED COMPONENTS Widgets)
set(CMAKE_AUTOMOC ON)
add_library(hsbc_rviz src/rviz/answer_panel.cpp include/hsbc_alignment/rviz/answer_panel.hpp)
target_include_directories(hsbc_rviz PUBLIC include ${catkin_INCLUDE_DIRS})
target_link_libraries(hsbc_rviz ${catkin_LIBRARIES} Qt5::Widgets)
add_dependencies(hsbc_rviz ${PROJECT_NAME}_generate_messages_cpp)
set(CMAKE_AUTOMOC OFF)

add_executable(hsbc_dataset src/tools/hsbc_dataset.cpp)
target_link_libraries(hsbc_dataset hsbc_ros)

add_executable(hsbc_bench_prefs bench/bench_prefs.cpp)
target_link_libraries(hsbc_bench_prefs hsbc_ros)

add_executable(hsbc_bench_mppi bench/bench_mppi.cpp)
target_link_libraries(hsbc_bench_mppi hsbc_config)
add_executable(hsbc_bench_train bench/bench_train.cpp)
target_link_libraries(hsbc_bench_train hsbc_config)
add_executable(hsbc_bench_render bench/bench_render.cpp)
target_link_libraries(hsbc_bench_render hsbc_render hsbc_config)
add_executable(hsbc_bench_oracle bench/bench_oracle.cpp)
target_link_libraries(hsbc_bench_oracle hsbc_config)
add_executable(hsbc_bench_labels bench/bench_labels.cpp)
target_link_libraries(hsbc_bench_labels hsbc_core)

install(TARGETS hsbc_core hsbc_config hsbc_render hsbc_ros hsbc_rviz hsbc_session hsbc_task hsbc_dataset preference_server synthetic_teacher learner planner clip_renderer query_markers
  hsbc_bench_mppi hsbc_bench_train hsbc_bench_oracle hsbc_bench_prefs hsbc_bench_render hsbc_bench_labels
  ARCHIVE DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION}
  LIBRARY DESTINATION ${CATKIN_PACKAGE_LIB_DESTINATION}
  RUNTIME DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})
catkin_install_python(PROGRAMS scripts/label_queries.py DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})
install(DIRECTORY include/ DESTINATION ${CATKIN_GLOBAL_INCLUDE_DESTINATION})
install(FILES plugin_description.xml DESTINATION ${CATKIN_PACKAGE_SHARE_DESTINATION})
install(PROGRAMS scripts/respawn_node.py DESTINATION ${CATKIN_PACKAGE_SHARE_DESTINATION}/scripts)  # the launch files' launch-prefix
install(DIRECTORY config models launch rviz DESTINATION ${CATKIN_PACKAGE_SHARE_DESTINATION})

# ---- tests: gtest tier (no ROS master needed)
if(CATKIN_ENABLE_TESTING)
  catkin_add_gtest(test_core_units
    test/core/test_reward_ensemble.cpp
    test/core/test_hsbc_rules.cpp
    test/core/test_gamma_auto.cpp
    test/core/test_robust_learners.cpp
    test/core/test_teachers.cpp
    test/core/test_task.cpp
    test/core/test_declared_reward.cpp
    test/core/test_bring_your_own_robot.cpp
    test/core/test_config.cpp
    test/core/test_preference_store.cpp
    test/core/test_fuzz_readers.cpp
    test/core/test_main.cpp)
  target_link_libraries(test_core_units hsbc_config)
  target_compile_definitions(test_core_units PRIVATE HSBC_TEST_CONFIG_DIR="${CMAKE_CURRENT_SOURCE_DIR}/config"
                                                     HSBC_SESSION_EXE="$<TARGET_FILE:hsbc_session>"
                                                     HSBC_TASK_EXE="$<TARGET_FILE:hsbc_task>")
  add_dependencies(test_core_units hsbc_session hsbc_task)
  catkin_add_gtest(test_core_planning
    test/core/test_mppi.cpp
    test/core/test_training.cpp
    test/core/test_closed_loop.cpp
    test/core/test_checkpoint.cpp
    test/core/test_learner_plugins.cpp
    test/core/test_main.cpp)
  target_link_libraries(test_core_planning hsbc_config)
  target_compile_definitions(test_core_planning PRIVATE HSBC_TEST_CONFIG_DIR="${CMAKE_CURRENT_SOURCE_DIR}/config"
                                                        HSBC_SESSION_EXE="$<TARGET_FILE:hsbc_session>")
  add_dependencies(test_core_planning hsbc_session)

  catkin_add_gtest(test_render test/render/test_render.cpp test/core/test_main.cpp)
  target_link_libraries(test_render hsbc_render hsbc_config)
  target_compile_definitions(test_render PRIVATE HSBC_TEST_CONFIG_DIR="${CMAKE_CURRENT_SOURCE_DIR}/config")

  # message converters, no master
  catkin_add_gtest(test_ros_conversions test/ros/test_conversions.cpp)
  target_link_libraries(test_ros_conversions hsbc_ros)
  target_compile_definitions(test_ros_conversions PRIVATE HSBC_DATASET_EXE="$<TARGET_FILE:hsbc_dataset>")
  add_dependencies(test_ros_conversions hsbc_dataset)
  # the query markers (rviz's 3D view of the pending query), no master
  catkin_add_gtest(test_ros_query_markers test/ros/test_query_markers.cpp test/core/test_main.cpp)
  target_link_libraries(test_ros_query_markers hsbc_ros)
  target_compile_definitions(test_ros_query_markers PRIVATE HSBC_TEST_CONFIG_DIR="${CMAKE_CURRENT_SOURCE_DIR}/config")

  # rostest tier: the real nodes, with their own master
  find_package(rostest REQUIRED)
  find_package(roslaunch REQUIRED)
  add_rostest_gtest(test_ros_session test/ros/session.test test/ros/test_session.cpp)
  target_link_libraries(test_ros_session hsbc_ros)
  add_rostest_gtest(test_ros_preference_server test/ros/preference_server.test test/ros/test_preference_server.cpp)
  target_link_libraries(test_ros_preference_server hsbc_ros)
  add_rostest_gtest(test_ros_resume test/ros/resume.test test/ros/test_resume.cpp)
  target_link_libraries(test_ros_resume hsbc_ros)
  target_compile_definitions(test_ros_resume PRIVATE HSBC_LEARNER_EXE="$<TARGET_FILE:learner>")
  add_dependencies(test_ros_resume learner preference_server synthetic_teacher)
  add_rostest_gtest(test_ros_planner test/ros/planner.test test/ros/test_planner.cpp)
  target_link_libraries(test_ros_planner hsbc_ros)
  add_rostest(test/ros/two_planners.test DEPENDENCIES test_ros_session)
  add_rostest(test/ros/label_queries.test DEPENDENCIES preference_server)
  add_rostest(test/ros/teacher_waits.test DEPENDENCIES preference_server synthetic_teacher)
  add_rostest(test/ros/query_markers.test DEPENDENCIES preference_server query_markers)
  add_rostest(test/ros/rviz_panel.test DEPENDENCIES preference_server clip_renderer query_markers hsbc_rviz)
  add_rostest(test/ros/human_session.test DEPENDENCIES learner planner preference_server synthetic_teacher clip_renderer
    query_markers)
  add_rostest(test/ros/no_reward_session.test DEPENDENCIES learner preference_server)
  add_rostest(test/ros/readme_commands.test DEPENDENCIES learner preference_server hsbc_dataset)
  # scripts: the session plots (Python, no master)
  catkin_add_nosetests(test/scripts/test_plot_session.py)
  catkin_add_nosetests(test/scripts/test_respawn_node.py)
  catkin_add_nosetests(test/scripts/test_paired.py)
  catkin_add_nosetests(test/scripts/test_table.py)
  catkin_add_nosetests(test/scripts/test_docs_links.py)
  # faults: each node and the master killed in a short session (run_session.sh, a master of its own)
  catkin_add_nosetests(test/scripts/test_faults.py DEPENDENCIES learner planner preference_server synthetic_teacher)
  # relative paths in launch arguments: from the directory roslaunch ran in (run_session.sh, a master of its own)
  catkin_add_nosetests(test/scripts/test_launch_paths.py DEPENDENCIES learner planner preference_server synthetic_teacher)
  roslaunch_add_file_check(launch/learn.launch)
  roslaunch_add_file_check(launch/planners.launch)
  roslaunch_add_file_check(launch/learn_human.launch)
  roslaunch_add_file_check(launch/replay.launch dataset:=/tmp/preferences.log)
endif()
