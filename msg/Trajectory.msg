# An executed rollout, as a planner node returns it: states x_t, actions u_t, the reward-input features of
# (x_t, u_t) and the ground-truth reward, t = 0..length-1. Arrays are step-major (value i of step t at [t*n + i]).
string task
string task_fingerprint   # digest of the planner's task (hsbc::task_fingerprint); the learner checks it
uint64 seed               # the request's seed (start state, sampling and exploration noise)
float64 dt                # seconds per control step
int32 length              # T
int32 feature_dim         # d
float32[] features        # d per step
float64[] true_reward     # one per step (zeros when the task has no ground truth)
int32 nq
int32 nv
int32 nu
float64[] qpos            # nq per step
float64[] qvel            # nv per step
float64[] actions         # nu per step, normalised to [-1, 1] (exploration noise included)
int32 dropped_samples     # MPPI sample rollouts dropped as unstable while planning it
bool unstable             # the executed simulation went unstable; the trajectory stops before that step
