"""Device back-ends for ``dentical run``: sim, meca500, netft, spindle (a later issue).

Device libraries (mecademicpy, canopen, python-can) are optional extras:
``pip install 'dentical[devices]'``.
"""
