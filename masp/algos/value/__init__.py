"""A learned value for the dispatcher: approximate dynamic programming past the myopic planners (issue #28).

``features`` turns a vehicle's post-decision state (its route, the fleet's places, the demand still to come)
into numbers; ``model`` is the value network over them (torch for training, numpy for deciding) and its file;
``dispatcher`` is best-of-k cheapest insertion scored by cost plus value (with the value at zero, exactly
``reinsert_k``); ``config`` and ``training`` fit the value by n-step TD on the dispatcher's own decisions, with
experience replay, a target network and exploration over the candidate plans.
"""
