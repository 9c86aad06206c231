# Where a learning session stands.
time stamp
string task
string method
string state              # planning | asking | training | evaluating | paused | done | failed
string message
int32 round               # rounds completed
int32 rounds              # rounds in the session
int32 asked               # queries asked in the current round so far
int32 answered            # labels the current round has so far (between rounds: the last round's)
int32 skipped             # SKIP answers of the current round (another query is asked for each)
int32 outstanding         # queries asked and not answered yet
int32 total_labels
int32 survivors
int32 members
float64 mean_disagreement # of the last completed round's batch
float64 label_agreement
float64 gamma             # HSBC: the gamma in force after the last round (gamma auto: from the estimate); NaN otherwise
float64 noise_estimate    # gamma auto: the estimated share of false labels (NaN otherwise)
float64 last_eval_return  # NaN until the first evaluation
float64 oracle_return     # NaN unless evaluated
float64 t_rollout         # stage times of the last completed round, seconds
float64 t_query
float64 t_train
float64 t_eval
float64 t_round
string[] planners         # planner nodes serving the session's rollouts (empty: planned in the learner)
int32[] planner_rollouts  # rollouts each has returned so far
