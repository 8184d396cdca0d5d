"""The zenoh service: simulator publisher, learner service, router and embedded demo.

The per-agent processing step (``processor.AgentProcessor``) has no zenoh in it; offline
learning from MCAP uses it directly.
"""
