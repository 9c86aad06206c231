# A segment of an executed trajectory: what a preference query shows.
uint64 traj_seed          # seed of the rollout it was cut from
int32 start               # first step within that rollout
int32 length              # L steps
int32 feature_dim         # d
float32[] features        # reward-input features, d per step (step-major: features[t*d + i])
float64[] true_reward     # L per-step ground-truth rewards (empty when the task has none)
int32 nq
int32 nv
float64[] qpos            # nq per step (step-major), for rendering and replay
float64[] qvel            # nv per step
