"""Workers: the process that plans (``process``), the node (``python -m service.worker``)."""
