# The autopilot link as mavlink_bridge sees it: published at 1 Hz and whenever the link or
# the command state changes. Ages are wall-clock seconds (a radio link fails in real time).
uint8 LINK_WAITING=0
uint8 LINK_UP=1
uint8 LINK_LOST=2

std_msgs/Header header
uint8 link                             # LINK_*
float64 heartbeat_age_s                # since the autopilot's last HEARTBEAT (-1: none yet)
uint32 custom_mode                     # the autopilot's HEARTBEAT.custom_mode
bool commanding                        # setpoints go out: link up, command mode, fresh command
float64 command_age_s                  # since the last GuidanceCommand (-1: none yet)
uint32 setpoints_sent                  # MAVLink setpoint messages sent (retries included)
uint32 acks_accepted                   # COMMAND_ACK MAV_RESULT_ACCEPTED
uint32 acks_rejected                   # COMMAND_ACK with any other result
uint32 telemetry_received              # GLOBAL_POSITION_INT turned into odometry
uint32 telemetry_rejected              # GLOBAL_POSITION_INT refused (reason below)
uint32 link_losses                     # times the link was declared lost
string reason                          # why not commanding; a rejection of the last 5 s (empty: normal)
