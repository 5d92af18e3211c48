"""The interview played on the twin: the session, videos, wear reports and transfer tests."""
