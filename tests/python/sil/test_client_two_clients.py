"""Two clients on one bus (a console and a tool beside it, or a test's client and the CLI):
each counts its own request Seq, and every client receives every PARAM_RSP; an answer to
the other's request with the same Seq is not taken as this one's (Op and ParamId must match)."""
from flexarm.sil.rig import SilRig
from flexarm_protocol import params as prm


def test_answers_to_another_client_are_not_taken():
    rig = SilRig("two_link").start()
    try:
        with rig.client() as a, rig.client() as b:
            a.discover()
            b.discover()
            for _ in range(300):                       # every Seq, answers queued at a too
                b.get("ctl.move_ms.j1")
            miss = prm.lookup("sup.miss_limit")
            for _ in range(20):
                assert a.get("sup.miss_limit") == miss.from_raw(miss.raw_default)
                assert a.get("node.joints") == 2
    finally:
        rig.close()
