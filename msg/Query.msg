# A preference query: which of two segments is better?
int64 id
int32 round
int64 group               # queries submitted together; a synthetic teacher answers a group as one batch
float64 disagreement      # the ensemble's disagreement on the pair, in [0, 1]
time posted
time expires              # zero: never
Segment first
Segment second
