"""Neural-network building blocks shared by the learned models: layers, the weights format, schedules."""
