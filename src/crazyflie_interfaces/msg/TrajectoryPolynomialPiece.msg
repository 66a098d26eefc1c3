# One piece of a piecewise-polynomial trajectory: p(t) = sum_k c_k t^k for t in [0, duration],
# per axis (8 coefficients each, lowest order first); x, y, z in metres, yaw in radians, t in
# seconds.

float32[] poly_x
float32[] poly_y
float32[] poly_z
float32[] poly_yaw
# Length of the piece.
builtin_interfaces/Duration duration
