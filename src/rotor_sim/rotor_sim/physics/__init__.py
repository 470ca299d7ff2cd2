"""The forces and the equations of motion: AMB and rub forces, plant, contact events, integrators, shaft."""
