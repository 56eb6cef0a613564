# Every marker the camera saw in one image (an empty list: it saw none).
std_msgs/Header header
MarkerDetection[] detections
