"""The lab's habitat: a transport to its tcp-messages services, a prey guard, and a fake habitat for the bench."""
