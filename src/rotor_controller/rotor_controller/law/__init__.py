"""The control law: PD pole currents and the derivative filter."""
