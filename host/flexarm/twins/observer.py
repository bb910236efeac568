"""Double-precision twin of firmware/core/observer.c (current-estimator form):
    correct: x += M (y - C x - D u_prev);  predict: x = Phi x + Gam u
State [theta, delta.., theta_d, delta_d..] in SI; y in SI (rad, m/s^2)."""
import numpy as np


class Observer:
    def __init__(self, design, theta0=0.0):
        self.d = design
        self.reset(theta0)

    def reset(self, theta0=0.0):
        self.x = np.zeros(self.d.Phi.shape[0])
        self.x[0] = theta0

    def correct(self, y, u_prev):
        y = np.asarray(y, float)
        self.innov = y - self.d.C @ self.x - self.d.D * u_prev
        self.x = self.x + self.d.M @ self.innov

    def predict(self, u):
        self.x = self.d.Phi @ self.x + self.d.Gam * u
