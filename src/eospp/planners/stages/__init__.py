"""The stages of the eospp planner's pipeline (assign → guide → seed → search → safety),
each a small object or function with its state passed in and returned
(docs/architecture.md, The planner as stages)."""
