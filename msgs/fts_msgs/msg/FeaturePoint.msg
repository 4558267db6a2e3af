# A named feature point of a model (P1, P2, docking port, grapple fixture),
# in the frame of the enclosing message's header.

string name
geometry_msgs/Point position
