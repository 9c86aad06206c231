# The queries waiting for an answer (latched), oldest id first. Segments are sent in full.
time stamp
Query[] queries
int64[] expired           # ids that expired since the previous message (the learner asks them again)
