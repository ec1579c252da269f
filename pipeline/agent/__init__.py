"""The chat agent: prompts, command grammar and handling per protocol, chat loop, LLM backends, planners."""
