"""Speed, accuracy and stability of the predictor's methods, measured on the same inputs, and the
cheapest model fidelity each scene needs: offline studies of the kinematics and dynamics."""
