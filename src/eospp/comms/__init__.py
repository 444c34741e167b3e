"""Decentralised flight: what the UAVs tell each other (`message`), the network that
carries it (`model`: the `[comms]` table; `network`: the in-process emulator) and the
planner that flies every UAV on what it has heard (`decentralised`)."""
