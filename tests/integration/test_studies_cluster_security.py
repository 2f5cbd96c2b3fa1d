"""A study's LocalCluster lets in no one but the study: TLS with credentials made for it, so a
local process that finds its port cannot run code in its workers; and no address is shown."""

from __future__ import annotations

import os

import pytest
from dask.distributed import Client
from distributed.security import Security

from backend.studies.cluster import open_cluster


# Alone: distributed gives a client's IO loop 10 s to start; beside other tests on 3 xdist
# workers the third client's did not, twice in two runs (it passes alone in 1.6 s).
@pytest.mark.alone
def test_a_client_without_the_studys_credentials_cannot_connect() -> None:
    with open_cluster(None, 1) as (client, info):
        address = client.scheduler.address
        assert address.startswith("tls://"), address
        assert client.run(os.getpid)  # the study's own client reaches its worker
        assert "tls" not in info.label and "127.0.0.1" not in info.label
        assert info.label == "LocalCluster, TLS (1 workers)"
        # a plain client: Dask will not even try TLS without a context, and plain TCP to the
        # TLS port gets no answer
        with pytest.raises(TypeError, match="TLS expects"):
            Client(address, timeout=3)
        with pytest.raises((OSError, TimeoutError)):
            Client(address.replace("tls://", "tcp://", 1), timeout=3)
        # even with TLS, credentials of its own (another CA) are refused
        with pytest.raises((OSError, TimeoutError)):
            Client(address, security=Security.temporary(), timeout=3)
