"""What an agent embeds: the runtime monitor (`monitor`), its gymnasium shield (`shield`), the
audit log (`audit`) and its replay (`replay`), and the feature binding for highway-env
(`highway_features`).
"""
