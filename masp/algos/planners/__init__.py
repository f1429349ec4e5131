"""Planners: policies that route the shuttles themselves from the env's world, with no training.

``registry`` names every planner (``make_planner``); ``heuristics`` holds the greedy ones and the stops and
steering all share, ``insertion`` the route-based dispatchers and their time windows, ``batch`` the batch
assignment of trips by CP-SAT (``batch_assign``), ``replan`` the rolling re-planning on the DARP solvers
(``masp.algos.darp``), ``lookahead`` the planners that sample the future, ``guided`` the published env's
reference policy.
"""
