"""Anti-skid (wheel slide protection) controllers behind one interface, and their bench."""
