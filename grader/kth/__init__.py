"""Grading KTH DD2410's Mapping assignment (`update_map`, `inflate_map`): E or C.

Read in this order: `runs` (one solution on one bag in the sandbox, its capture read back),
`compare` (the E and C criteria against the reference's capture), `grade` (every bag, the
reference's runs cached, E / C / F), `update_hints` and `mistakes` (what a failing map or update
matches), `check` (`occugrid check kth`: the same criteria against the shipped correct maps).
"""
