"""The online policies, each planning one robot's route from its ``RobotView``; ``registry``
names them."""
