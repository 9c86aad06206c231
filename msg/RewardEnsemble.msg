# A reward ensemble, enough to rebuild it: M MLPs input_dim -> hidden -> ReLU -> hidden -> ReLU -> hidden -> ReLU
# -> 1 -> tanh. Member m's parameters are params[m*num_params : (m+1)*num_params], laid out W1 (hidden x input_dim,
# column-major), b1, W2, b2, W3, b3, w4, b4.
time stamp
string task
string method
int32 round               # rounds completed when it was published
int32 members
int32 input_dim
int32 hidden
int32 num_params
float32[] params
