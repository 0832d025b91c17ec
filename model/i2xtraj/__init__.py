"""I2XTraj-RT: the reference trajectory-prediction model of i2x-rt (train, evaluate, export)."""
