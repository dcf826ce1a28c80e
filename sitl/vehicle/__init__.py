"""The simulated vehicle: 6-DOF NPS AUV dynamics (eq. 1 and 2), actuators and a fixed-step integrator."""
