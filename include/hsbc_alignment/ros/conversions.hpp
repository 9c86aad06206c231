#pragma once
#include <memory>
#include <string>
// Converters between the core's types and the package's messages. Static functions, no node, no master: unit-tested
// without roscore. Conversions from messages check shapes and throw std::invalid_argument naming the field.
#include <hsbc_alignment/Answer.h>
#include <hsbc_alignment/LearningStatus.h>
#include <hsbc_alignment/PlanTrajectoryAction.h>
#include <hsbc_alignment/Query.h>
#include <hsbc_alignment/QueryHeader.h>
#include <hsbc_alignment/RewardEnsemble.h>
#include <hsbc_alignment/Segment.h>
#include <hsbc_alignment/Trajectory.h>

#include "hsbc_alignment/core/preference_store.hpp"
#include "hsbc_alignment/core/mppi.hpp"
#include "hsbc_alignment/core/reward_ensemble.hpp"
#include "hsbc_alignment/core/session.hpp"
#include "hsbc_alignment/core/trajectory.hpp"

namespace hsbc_ros {

hsbc_alignment::Segment to_msg(const hsbc::Segment& s);
hsbc::Segment from_msg(const hsbc_alignment::Segment& m);

hsbc_alignment::Query to_msg(const hsbc::Query& q, int64_t group = 0, double posted = 0, double expires = 0);
hsbc_alignment::Query to_msg(const hsbc::PendingQuery& p);
/// The query's id, round, group, disagreement and times, without its segments.
hsbc_alignment::QueryHeader to_header_msg(const hsbc::PendingQuery& p);
hsbc::Query from_msg(const hsbc_alignment::Query& m);

/// Answer constants <-> the core's enum; from_answer_code returns false for a value that is no answer.
uint8_t to_answer_code(hsbc::Answer a);
bool from_answer_code(uint8_t code, hsbc::Answer& out);

hsbc_alignment::RewardEnsemble to_msg(const hsbc::RewardEnsemble& e);
hsbc::RewardEnsemble from_msg(const hsbc_alignment::RewardEnsemble& m);

hsbc_alignment::Trajectory to_msg(const hsbc::Trajectory& t, const std::string& fingerprint);
hsbc::Trajectory from_msg(const hsbc_alignment::Trajectory& m);

/// A rollout request as an action goal (the ensemble's weights travel with it; request.progress does not).
hsbc_alignment::PlanTrajectoryGoal to_goal(const hsbc::RolloutRequest& r, const std::string& fingerprint);
/// A goal as a request: `ensemble` receives the goal's ensemble and request.ensemble points to it. Start state:
/// `start_qpos`/`start_qvel` get the goal's (both empty when none). Throws std::invalid_argument naming the field.
hsbc::RolloutRequest from_goal(const hsbc_alignment::PlanTrajectoryGoal& g, std::unique_ptr<hsbc::RewardEnsemble>& ensemble);

}  // namespace hsbc_ros
