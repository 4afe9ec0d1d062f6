"""Infrastructure that every layer may use and that knows nothing of quadrotors.

Nothing is imported here, so that importing one of these modules stays light.
"""
