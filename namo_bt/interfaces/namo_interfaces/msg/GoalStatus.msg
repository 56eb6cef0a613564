# The state of one load or unload goal, published on <action>/status at every change.
uint8 RUNNING=0
uint8 SUCCEEDED=1
uint8 FAILED=2
uint8 CANCELED=3
builtin_interfaces/Time stamp  # robot clock
string goal_id
uint8 state
string reason                  # why it failed or was canceled ("" otherwise)
