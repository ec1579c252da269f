"""The chat agent (DESIGN.md §3 Agent, §4): prompt, command grammar, chat loop, LLM backends, planners."""
