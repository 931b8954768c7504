"""The host shell: transport, device client, session runner, camera feed, recording writer/reader/recovery, replay, live view, output safety."""
