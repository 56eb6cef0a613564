# One movable obstacle seen by the camera: its centre's range and bearing in the camera
# frame's parent (base_link), REP-103 (bearing counter-clockwise from x forward).
int32 id              # the ArUco marker id the MO carries
float64 range         # [m], >= 0
float64 bearing       # [rad]
float64[4] covariance # 2x2 row-major over (range [m], bearing [rad])
