"""matcha-pipeline: a robot that chats with its environment (Matcha, IROS 2023) as a DVC pipeline."""

__version__ = "0.1.0"
