# Integration tests: real services over real DDS, a domain id per test (shell or C drivers).
