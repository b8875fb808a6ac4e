"""Recording a mission: one MCAP file of what the rover saw, thought and did."""
