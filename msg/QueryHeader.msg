# A pending query without its segments (ListPending with with_segments false).
int64 id
int32 round
int64 group               # queries submitted together
float64 disagreement      # the ensemble's disagreement on the pair, in [0, 1]
time posted
time expires              # zero: never
