"""What the tests share: sessions and batch folders written for them, the examples loaded."""
