# An answer to a preference query, as accepted by the preference server.
uint8 FIRST=0
uint8 SECOND=1
uint8 EQUAL=2
uint8 SKIP=3
int64 query_id
uint8 answer
string answerer
time stamp
