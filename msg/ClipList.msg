# The pending queries whose clips are ready (latched), oldest id first.
time stamp
Clip[] clips
