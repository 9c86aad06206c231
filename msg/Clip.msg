# A query's clip is ready: both segments side by side (first on the left, "1"; second on the right, "2").
int64 query_id
int32 round
string path               # the clip file (GIF or MP4), complete when this is published
int32 frames
int32 width               # of the whole frame (both views and the gap)
int32 height
float64 fps
time posted               # when the query was submitted
time ready                # when its clip was written
float64 render_seconds    # rendering and encoding time
